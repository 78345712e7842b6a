"""Unsupervised word segmentation on lattices (latticelm-equivalent, Neubig et al. 2012 [20]).

:class:`Segmenter` runs K independent Markov chains of the blocked Gibbs sampler in
``ffbs.py`` over the hierarchical Pitman-Yor word bigram of ``pitman_yor.py``.  Each chain's
final state is one *list* of word sequences (Sec. 3.3.1): the procedure of Algorithm 1 picks
among lists by mutual information, so the lists must differ, and K thinned samples of one
chain would be strongly autocorrelated (a whole sweep moves few words once the chain has
settled); K chains with their own seeds give K draws that are independent given the data.

The state survives :meth:`Segmenter.set_corpus`: a new set of lattices for the same
utterances (the next iteration of Algorithm 1 recognises them with a better language model)
keeps every chain's counts and current words, and the next sweep simply removes each
utterance's old words and samples new ones from its new lattice (warm start).

Example::

    >>> from rescam.lexicon.segmenter import Segmenter, SegmenterSettings
    >>> seg = Segmenter(units=("a", "b", "c"), settings=SegmenterSettings(sweeps=5), n_chains=2, seed=0)
    >>> seg.set_text([("a", "b", "c"), ("a", "b")])
    >>> _ = seg.run()
    >>> len(seg.lists().words)
    2
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rescam.lexicon import ffbs, pitman_yor
from rescam.lexicon.channel import ChannelSettings, add_channel, channel_closeness, single_phoneme_units
from rescam.lexicon.lattice import Lattice
from rescam.lexicon.segments import CorpusSegments, Vocabulary, corpus_segments, text_lattice
from rescam.lexicon.block_moves import block_move_sweep
from rescam.lexicon.type_moves import type_move_sweep


@dataclass(frozen=True)
class SegmenterSettings:
    """Sampler settings (config section ``segmentation``)."""

    max_units: int = 8              # longest word, in units
    max_paths: int = 24             # beam of partial paths per start node and depth
    acoustic_scale: float = 1.0     # multiplies the lattice's acoustic log scores
    lm_scale: float = 0.0           # multiplies the lattice's LM log scores (0: the segmenter's own LM only)
    sweeps: int = 100               # sweeps of a cold start
    warm_sweeps: int = 10           # sweeps after set_corpus on a running sampler
    anneal_sweeps: int = 0          # first sweeps with a temperature falling to 1
    anneal_start: float = 2.0       # temperature of the first annealed sweep
    resample_hyper: bool = True     # Teh's auxiliary-variable draws of d and theta per level
    resample_length: bool = False   # conjugate draws of lam too (see docs/segmentation.md)
    discount_prior: tuple[float, float] = (1.0, 1.0)   # Beta(a, b) of each level's d
    strength_prior: tuple[float, float] = (10.0, 1.0)  # Gamma(shape, rate) of each level's theta
    # Gamma(shape, rate) of the word bigram's theta (level 0) alone; None: strength_prior
    bigram_strength_prior: tuple[float, float] | None = None
    length_mean: float = 3.0        # Poisson mean of (units - 1) of a new word
    length_prior: tuple[float, float] = (50.0, 10.0)   # Gamma(shape, rate) of that mean
    eos_base: float = 0.1           # G0(EOS)
    type_moves: int = 20            # split/merge proposals after each sweep (lexicon/type_moves.py)
    block_moves: int = 0            # block moves over mixed sites after them (lexicon/block_moves.py; off)
    channel: ChannelSettings = ChannelSettings()   # intended words one unit from a spelling (channel.py; off)

    def __post_init__(self) -> None:
        checks = {
            "max_units": self.max_units >= 1, "max_paths": self.max_paths >= 1,
            "acoustic_scale": self.acoustic_scale > 0, "lm_scale": self.lm_scale >= 0, "sweeps": self.sweeps >= 1,
            "warm_sweeps": self.warm_sweeps >= 0, "anneal_sweeps": self.anneal_sweeps >= 0,
            "anneal_start": self.anneal_start >= 1.0, "length_mean": self.length_mean > 0,
            "eos_base": 0.0 < self.eos_base < 1.0,
            "discount_prior": min(self.discount_prior) > 0, "strength_prior": min(self.strength_prior) > 0,
            "bigram_strength_prior": self.bigram_strength_prior is None or min(self.bigram_strength_prior) > 0,
            "length_prior": min(self.length_prior) > 0, "type_moves": self.type_moves >= 0,
            "block_moves": self.block_moves >= 0,
        }
        for name, ok in checks.items():
            if not ok:
                raise ValueError(f"segmentation.{name}: invalid value {getattr(self, name)!r}")


@dataclass
class WordLists:
    """K lists of word sequences over one shared vocabulary (what leaves ``lexicon/``)."""

    words: list[list[list[str]]]            # [K][N] word strings
    names: tuple[str, ...]

    @property
    def vocab(self) -> tuple[str, ...]:
        return tuple(sorted({w for lst in self.words for utt in lst for w in utt}))

    def arrays(self, vocab: tuple[str, ...] | None = None, pad_to: int | None = None):
        """(ids [K, N, T] int32, mask [K, N, T] bool, vocab): padded word ids for the models."""
        vocab = self.vocab if vocab is None else tuple(vocab)
        index = {w: i for i, w in enumerate(vocab)}
        T = max(len(u) for lst in self.words for u in lst)
        T = T if pad_to is None else max(T, pad_to)
        K, N = len(self.words), len(self.words[0])
        ids = np.zeros((K, N, T), np.int32)
        mask = np.zeros((K, N, T), bool)
        for k, lst in enumerate(self.words):
            for n, utt in enumerate(lst):
                ids[k, n, :len(utt)] = [index[w] for w in utt]
                mask[k, n, :len(utt)] = True
        return ids, mask, vocab

    def lexicon(self, k: int) -> set[str]:
        return {w for utt in self.words[k] for w in utt}

    def write(self, out: Path) -> None:
        """``list_KK.txt`` (one utterance a line, words space-separated) and ``lists.npz``."""
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        for k, lst in enumerate(self.words):
            (out / f"list_{k:02d}.txt").write_text("".join(" ".join(u) + "\n" for u in lst))
        ids, mask, vocab = self.arrays()
        np.savez(out / "lists.npz", words=ids, mask=mask, vocab=np.asarray(vocab), names=np.asarray(self.names))


@dataclass
class _Chain:
    state: pitman_yor.HPYState
    rng: np.random.Generator
    path_seg: np.ndarray
    path_words: np.ndarray
    path_len: np.ndarray
    sweeps_done: int = 0
    log_z: list[float] = field(default_factory=list)


class Segmenter:
    """K chains of the lattice word segmenter over a fixed unit inventory.

    ``unit_phonemes`` (one phoneme tuple per unit) is read only by the optional substitution
    channel (``settings.channel``, ``channel.py``): it compares units by their phonemes.
    """

    def __init__(self, units, settings: SegmenterSettings | None = None, *, n_chains: int = 10,
                 seed: int = 0, separator: str = "", unit_phonemes=None):
        if n_chains < 1:
            raise ValueError(f"n_chains must be >= 1, got {n_chains}")
        self.settings = settings or SegmenterSettings()
        self.vocab = Vocabulary(units, separator=separator)
        self._close = channel_closeness(self.vocab.units, unit_phonemes) if self.settings.channel.active else None
        self._single = single_phoneme_units(self.vocab.units, unit_phonemes)
        self.n_chains = n_chains
        self._seeds = np.random.SeedSequence(seed).spawn(n_chains)
        self.chains: list[_Chain] = []
        self.corpus: CorpusSegments | None = None

    # ------------------------------------------------------------------ data
    def set_text(self, utterances, names=None) -> None:
        """1-best text input: each utterance a sequence of unit labels (no lattice)."""
        names = names or [f"utt{n:04d}" for n in range(len(utterances))]
        self.set_corpus([text_lattice(u, name) for u, name in zip(utterances, names)])

    def set_corpus(self, lattices: list[Lattice]) -> None:
        """Use these lattices (one per utterance); keeps chain states when already running."""
        if self.corpus is not None and len(lattices) != self.corpus.n_utterances:
            raise ValueError(f"set_corpus: {len(lattices)} lattices for a sampler of "
                             f"{self.corpus.n_utterances} utterances")
        s = self.settings
        self.corpus = corpus_segments(lattices, self.vocab, max_units=s.max_units, max_paths=s.max_paths,
                                      acoustic_scale=s.acoustic_scale, lm_scale=s.lm_scale)
        if self._close is not None:
            self.corpus = add_channel(self.corpus, self.vocab, self._close, s.channel, self._single)
        w_off, w_units = self.vocab.arrays()
        N = self.corpus.n_utterances
        bound = int(np.sum(self.corpus.longest) + N)          # tokens (words + EOS) of any state
        if not self.chains:
            for seq in self._seeds:
                st = pitman_yor.new_state(len(self.vocab.units), w_off, w_units, pool=4 * bound + 16,
                                          hash_size=4 * bound, lam=s.length_mean, g_eos=s.eos_base)
                T = int(np.max(self.corpus.longest)) + 1
                self.chains.append(_Chain(st, np.random.default_rng(seq), np.zeros((N, T), np.int64),
                                          np.zeros((N, T), np.int64), np.zeros(N, np.int64)))
        else:
            T = int(np.max(self.corpus.longest)) + 1
            for ch in self.chains:
                if ch.path_words.shape[1] < T:
                    pad = T - ch.path_words.shape[1]
                    ch.path_words = np.pad(ch.path_words, ((0, 0), (0, pad)))
                    ch.path_seg = np.pad(ch.path_seg, ((0, 0), (0, pad)))
        self._bound = bound
        for ch in self.chains:
            self._ensure_capacity(ch)

    def _ensure_capacity(self, ch: _Chain) -> None:
        """Room for one more sweep: bigram entries are never freed (ids stay valid), so a sweep
        may add up to one entry per token, plus as many again for each type move and twice as
        many for each block move (two passes)."""
        w_off, w_units = self.vocab.arrays()
        moves = self.settings.type_moves + 2 * self.settings.block_moves
        ch.state = pitman_yor.grow(ch.state, w_off, w_units, min_free_tables=4 * self._bound + 16,
                                   min_free_entries=2 * self._bound * (1 + moves))

    # ------------------------------------------------------------------ sampling
    def _temperature(self, sweep: int) -> float:
        s = self.settings
        if sweep >= s.anneal_sweeps:
            return 1.0
        return s.anneal_start ** (1.0 - sweep / s.anneal_sweeps)

    def run(self, sweeps: int | None = None, progress: bool = False) -> np.ndarray:
        """Run ``sweeps`` sweeps of every chain (default: ``sweeps`` cold, ``warm_sweeps`` warm).

        Returns the summed log Z of each sweep, [chains, sweeps].
        """
        if self.corpus is None:
            raise ValueError("no corpus: call set_corpus or set_text first")
        if sweeps is None:
            sweeps = self.settings.sweeps if self.chains[0].sweeps_done == 0 else self.settings.warm_sweeps
        c = self.corpus
        scratch_a = np.empty(c.max_segments())
        scratch_p = np.empty(c.max_segments())
        scratch_w = np.empty(max(c.max_in_degree(), 1))
        memo = ffbs.unit_memo(self.chains[0].state)
        bar = None
        if progress:
            from tqdm import tqdm
            bar = tqdm(total=sweeps * self.n_chains, desc="segmentation sweeps", unit="sweep")
        out = np.zeros((self.n_chains, sweeps))
        for k, ch in enumerate(self.chains):
            for i in range(sweeps):
                out[k, i] = self._sweep(ch, scratch_a, scratch_p, scratch_w, memo)
                if bar is not None:
                    bar.update(1)
        if bar is not None:
            bar.close()
        return out

    def _sweep(self, ch: _Chain, sa, sp, sw, memo) -> float:
        c = self.corpus
        self._ensure_capacity(ch)
        pitman_yor.seed_numba(int(ch.rng.integers(2**31 - 1)))
        order = ch.rng.permutation(c.n_utterances).astype(np.int64)
        inv_temp = 1.0 / self._temperature(ch.sweeps_done)
        log_z = ffbs.sweep(ch.state, order, c.n_nodes, c.seg_off, c.node_off, c.seg_start, c.seg_word,
                           c.seg_ac, c.out_ptr, c.in_ptr, c.in_idx, ch.path_seg, ch.path_words,
                           ch.path_len, inv_temp, sa, sp, sw, *memo)
        if self.settings.type_moves > 0:
            # split/merge of whole word types: moves that one-utterance blocks cannot make
            type_move_sweep(ch.state, c, ch.path_seg, ch.path_words, ch.path_len,
                            n_proposals=self.settings.type_moves, max_units=self.settings.max_units,
                            inv_temp=inv_temp)
        if self.settings.block_moves > 0:
            # w against w1 w2 where both stand (mixed states the type moves cannot leave)
            block_move_sweep(ch.state, c, ch.path_seg, ch.path_words, ch.path_len,
                             n_proposals=self.settings.block_moves, max_units=self.settings.max_units,
                             inv_temp=inv_temp)
        if self.settings.resample_hyper:
            s = self.settings
            pitman_yor.resample_hyper(ch.state, self._hyper_prior(), np.asarray(s.length_prior, np.float64),
                                      s.resample_length)
        ch.sweeps_done += 1
        ch.log_z.append(float(log_z))
        return float(log_z)

    def _hyper_prior(self) -> np.ndarray:
        """(a_d, b_d, a_theta, b_theta) per level: the same for every level except level 0's
        strength with ``bigram_strength_prior``."""
        s = self.settings
        prior = np.tile(np.array([*s.discount_prior, *s.strength_prior], np.float64), (pitman_yor.N_LEVELS, 1))
        if s.bigram_strength_prior is not None:
            prior[0, 2:] = s.bigram_strength_prior
        return prior

    # ------------------------------------------------------------------ results
    def lists(self) -> WordLists:
        """The current word sequences of every chain."""
        words = [[[self.vocab.spell(int(w)) for w in ch.path_words[n, :ch.path_len[n]]]
                  for n in range(self.corpus.n_utterances)] for ch in self.chains]
        return WordLists(words=words, names=self.corpus.names)

    def hyperparameters(self) -> list[dict[str, list[float]]]:
        return [{"discount": ch.state.d.tolist(), "strength": ch.state.theta.tolist(),
                 "length_mean": float(ch.state.length[0])} for ch in self.chains]
