"""rescam.lexicon"""
