"""rescam.inference"""
