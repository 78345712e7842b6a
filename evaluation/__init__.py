"""rescam.evaluation"""
