"""rescam: ReSCAM and ReSCAM+O for unsupervised lexical acquisition of relative spatial concepts."""
__version__ = "0.1.0"
