"""rescam.lexicon: from utterances to candidate word-sequence lists (paper Sec. 3.3.1, 3.3.4).

Modules, in the order data flows through them:

- ``phonemes``: phoneme sets as data (``data/*.toml``), romaji <-> phonemes, syllables, PAR.
- ``lattice``: the weighted-DAG ``Lattice`` (forward-backward, N-best, pruning, epsilons);
  ``slf`` / ``openfst``: HTK SLF and OpenFst text files.
- ``recognizer``: the simulated phoneme recognizer (confusion matrix in ``data/``).
- ``ngram`` / ``recognition``: syllable, word and class n-gram LMs; recognition with a
  lexicon and an LM; word -> syllable lattices.
- ``segments`` / ``pitman_yor`` / ``ffbs`` / ``type_moves`` / ``segmenter``: latticelm-equivalent
  unsupervised word segmentation (Numba), K chains -> K lists; ``segmenter_reference`` is the
  same sampler in plain Python.
- ``pipeline``: scenes -> lattices -> lists, as ``rescam segment`` runs it.

What leaves this package for the models is arrays (``WordLists.arrays()``), never objects.
"""
