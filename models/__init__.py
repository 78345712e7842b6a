"""rescam.models"""
