"""Algorithm 1 (paper section 3.3, Fig. 4): the iterative estimation procedure, and the methods of
Table 9 as settings of that one procedure.

The loop of :func:`run_algorithm1` reads like the paper's pseudo-code::

    for iter = 1 to G:
        (i)   generating word sequences     recognise with the current LM, word -> syllable
                                            lattices, unsupervised segmentation -> K lists (3.3.1)
        (ii)  concept learning              ReSCAMGibbs on all K lists at once (3.3.2)
        (iii) selecting a list              the list with the largest I^R of eq. (16) (3.3.3)
        (iv)  updating the language model   class 3-gram from the selected list (3.3.4)
    (i)  final iteration: word sequences by speech recognition only (Fig. 4C)
    (ii) concept learning

Table 9's methods differ only in two switches: ``mutual_information`` (K lists and a selection,
or one list) and ``class_lm`` (the location words of the selected list share one class of a class
3-gram, or every word is its own class: a word 3-gram).  TRUEWORDS skips the loop and learns from
the transcripts.  ReSCAM+O (section 4.3) is ReSCAM with a third switch, ``objects``: concept
learning with the ReSCAM+O model, selection by I^O + I^R, and the object words of the selected
list in a class of their own.  G, K, the n-gram length, burn-in and iterations come from the config
(``[iterative]``, ``segmentation.lists``, ``recognition.lm_order``, ``inference``).
``iterative.selection`` changes how step (iii) picks the list (:func:`select_list`): other readings
of the mutual information, or the list closest to the others (``rescam.inference.consensus``);
none but eq. (16) is the paper's.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections import Counter
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np

from rescam.config import RescamConfig
from rescam.lexicon.ngram import lm_from_config
from rescam.lexicon.channel import pronunciation_variants
from rescam.lexicon.pipeline import channel_from_config, make_segmenter, phoneme_lattices, syllable_units
from rescam.lexicon.recognition import (Lexicon, build_lexicon, recognition_kwargs, recognize_corpus,
                                        syllable_lexicon, word_to_syllable_lattice)
from rescam.scenes.schema import SceneSet

from .consensus import consensus_scores, select_by_consensus
from .estimate import PARTITION_ESTIMATORS, point_estimate
from .fit import Fit, draws, fit
from .glue import free_words, merge_split, split_glued
from .mutual_information import (SELECTIONS, location_word_ids, mutual_information, object_mutual_information,
                                 object_plugin_mutual_information, plugin_mutual_information, type_mutual_information)

__all__ = ["Method", "METHODS", "get_method", "Iteration", "Algorithm1Result", "run_algorithm1",
           "LOCATION_CLASS", "PHASES", "SELECTION_RULES", "select_list"]

LOCATION_CLASS = "<LOC>"          # the class of the location words (Sec. 3.3.4)
OBJECT_CLASS = "<OBJ>"            # ReSCAM+O: the class of the object words (Sec. 4.3)
PHASES = ("recognition", "segmentation", "concept_learning", "mi_lm")
#: ``iterative.selection``: the three scores of a list (rescam.inference.mutual_information) and
#: "consensus" (rescam.inference.consensus: the list closest to the others, eq. 16 breaking ties)
SELECTION_RULES = SELECTIONS + ("consensus",)


@dataclass(frozen=True)
class Method:
    """One row of Table 9."""

    name: str
    label: str
    mutual_information: bool      # K lists, select by eq. (16); else one list
    class_lm: bool                # class 3-gram; else word 3-gram
    given_words: bool = False     # TRUEWORDS: the transcripts are the word sequences
    objects: bool = False         # ReSCAM+O (Sec. 4): object words and categories too

    @property
    def model(self) -> str:
        return "rescam+o" if self.objects else "rescam"


METHODS: dict[str, Method] = {m.name: m for m in (
    Method("baseline", "Baseline", mutual_information=False, class_lm=False),
    Method("mi", "MI", mutual_information=True, class_lm=False),
    Method("clm", "CLM", mutual_information=False, class_lm=True),
    Method("rescam", "CLM+MI (ReSCAM)", mutual_information=True, class_lm=True),
    Method("truewords", "TRUEWORDS", mutual_information=False, class_lm=False, given_words=True),
    Method("rescam+o", "ReSCAM+O", mutual_information=True, class_lm=True, objects=True),
)}


def get_method(name: str | Method) -> Method:
    if isinstance(name, Method):
        return name
    if name not in METHODS:
        raise ValueError(f"method: unknown method {name!r} (choose from {', '.join(METHODS)})")
    return METHODS[name]


@dataclass
class Iteration:
    """What one pass of the loop learned (kept so a user can see how learning evolved)."""

    iteration: int
    mutual_information: list[float]        # I^R of each list (eq. 16); one entry without MI
    selected: int                          # the list the LM was rebuilt from
    lexicon: list[str]                     # word types of the selected list
    location_words: list[str]              # per scene, w_{n z_n} of the selected list (posterior mode)
    object_words: list[str] | None         # ReSCAM+O: per scene, w_{n z^O_n} (posterior mode)
    concept_words: list[str]               # per concept, argmax_w phi_s (point estimate)
    concept_angles_deg: list[float]        # per concept, nu_s
    n_concepts: int
    ari: float | None                      # of the selected list, when the scenes have truth
    sentences: list[list[str]]             # the selected list: the corpus of the new LM
    seconds: dict[str, float]
    consensus: list[float] | None = None   # selection "consensus": each list's agreement A_k

    def summary(self) -> dict:
        """The per-iteration row of ``metrics.json`` (without the corpus)."""
        row = {"iteration": self.iteration, "mutual_information": self.mutual_information,
               "selected": self.selected, "n_concepts": self.n_concepts,
               "concept_words": self.concept_words, "lexicon_size": len(self.lexicon),
               "location_word_types": sorted(set(self.location_words)), "ari": self.ari,
               "seconds": self.seconds}
        if self.consensus is not None:
            row["consensus"] = self.consensus
        return row


@dataclass
class Algorithm1Result:
    method: Method
    iterations: list[Iteration]
    final: object                          # rescam.learn.LearnResult of the final concept learning
    final_words: list[list[str]] | None    # word sequences of the final recognition (Fig. 4C)
    seconds: dict[str, float] = field(default_factory=dict)


class _Timer:
    """Seconds per phase of Algorithm 1 (for ``metrics.json`` and the benchmarks)."""

    def __init__(self):
        self.total = dict.fromkeys(PHASES, 0.0)
        self.last = dict.fromkeys(PHASES, 0.0)

    @contextmanager
    def __call__(self, phase: str):
        start = time.perf_counter()
        try:
            yield
        finally:
            dt = time.perf_counter() - start
            self.total[phase] += dt
            self.last[phase] += dt

    def take(self) -> dict[str, float]:
        out, self.last = self.last, dict.fromkeys(PHASES, 0.0)
        return out


# --------------------------------------------------------------------------------- (i)
def recognize_lattices(phon, cfg: RescamConfig, lm, words, variants=None, nbest: bool = False):
    """Speech recognition with LM ``lm`` over a lexicon of every syllable plus ``words``; the word
    lattices keep the paths within ``iterative.lattice_beam`` of the best, as a recognizer's beam
    search would (the LM composition otherwise multiplies the paths by the LM states: at J=3 about
    3x the segments of the uniform-LM lattices, and 3x the segmentation time).  ``variants``: extra
    pronunciations (word -> phoneme strings) at the channel's weight ``segmentation.channel_eps``.
    ``nbest``: also each utterance's ``recognition.n_best`` best word sequences, ranked on the
    unpruned lattice (only the final recognition reads them)."""
    score = math.log(cfg.segmentation.channel_eps) if variants else 0.0
    lexicon = Lexicon(build_lexicon(words), variants=variants, variant_score=score)
    lm = lm or _uniform_lm()
    kwargs = recognition_kwargs(cfg.recognition)
    recs = recognize_corpus(phon, lexicon, lm, **(kwargs if nbest else {**kwargs, "n_best": 0}))
    beam = cfg.iterative.lattice_beam
    if math.isfinite(beam):
        r = cfg.recognition
        recs = [dataclasses.replace(x, word_lattice=x.word_lattice.prune(
            beam=beam, acoustic_scale=r.acoustic_scale, lm_scale=r.lm_scale)) for x in recs]
    return lexicon, recs


def _uniform_lm():
    from rescam.lexicon.ngram import UniformLM

    return UniformLM(syllable_units())     # Sec. 3.3.1: the initial LM has only the syllables


def recognize_words(phon, cfg: RescamConfig, lm, words, sentences=(), lists: int = 1) -> list[list[str]]:
    """Step (i) of the final iteration (Fig. 4C): the 1-best word sequence of each utterance.

    With ``iterative.final_channel``, the words of the selected list ``sentences`` get the
    channel's pronunciation variants (``rescam.lexicon.channel.pronunciation_variants``).
    ``lists``: how many lists ``sentences`` pools (``iterative.final_lm = "lists"``); a word needs
    ``lists`` times ``segmentation.channel_min_utterances`` sentences, the same share as in one list."""
    variants = final_variants(sentences, cfg, lists) if cfg.iterative.final_channel else None
    _, recs = recognize_lattices(phon, cfg, lm, words, variants, nbest=True)
    out = [list(r.best) for r in recs]
    for r, utt in zip(recs, out):
        if not utt:
            raise ValueError(f"{r.word_lattice.name}: final recognition gave an empty word sequence")
    return out


def final_variants(sentences, cfg: RescamConfig, lists: int = 1) -> dict:
    """The final recognition's pronunciation variants of the words of ``sentences``, which pool
    ``lists`` lists: the channel's count thresholds scale with ``lists``, so K copies of one list
    give the variants of that list."""
    channel = channel_from_config(cfg)
    channel = dataclasses.replace(channel, min_utterances=channel.min_utterances * lists)
    return pronunciation_variants(sentences, syllable_lexicon().values(), channel)


# --------------------------------------------------------------------------------- (ii)
def _round_up(n: int, bucket: int) -> int:
    """The smallest of bucket * {1, 2, 3, 4, 6, 8, 12, 16, ...} that is >= n (geometric steps, so a
    few shapes cover every list and the compiled sweep is reused)."""
    m = 1
    while bucket * m < n:   # 1 -> 2; a power of two p -> 3p/2; 3p/2 -> 2p
        m = 2 if m == 1 else (m * 3 // 2 if m & (m - 1) == 0 else m * 4 // 3)
    return bucket * m


#: Unused vocabulary entries added by :func:`padded_arrays` are named ``<pad:i>``.
PAD_PREFIX = "<pad:"


def padded_arrays(word_lists: list[list[list[str]]], cfg: RescamConfig):
    """Word ids [L, N, T], mask [L, N, T] and one vocabulary per list, all of one padded size V.

    Each list keeps its own dictionary (its word types, sorted), as if it were learned alone; V
    and T are padded up to the config's buckets with unused entries ``<pad:i>``, so shapes repeat
    across lists, iterations and trials and the compiled sweep is reused.  (Every list then has
    the same V, so eq. 16 compares lists under the same Dirichlet smoothing.)"""
    types = [sorted({w for u in lst for w in u}) for lst in word_lists]
    V = _round_up(max(len(t) for t in types), cfg.iterative.vocab_bucket)
    T = _round_up(max(len(u) for lst in word_lists for u in lst), cfg.iterative.words_bucket)
    L, N = len(word_lists), len(word_lists[0])
    ids, mask = np.zeros((L, N, T), np.int32), np.zeros((L, N, T), bool)
    vocabs = []
    for k, (lst, vocab) in enumerate(zip(word_lists, types)):
        index = {w: i for i, w in enumerate(vocab)}
        for n, utt in enumerate(lst):
            ids[k, n, :len(utt)] = [index[w] for w in utt]
            mask[k, n, :len(utt)] = True
        vocabs.append(tuple(vocab) + tuple(f"{PAD_PREFIX}{i}>" for i in range(V - len(vocab))))
    return ids, mask, vocabs


def _with_chains(cfg: RescamConfig, chains: int) -> RescamConfig:
    return cfg.model_copy(update={"inference": cfg.inference.model_copy(update={"num_chains": chains})})


def learn_concepts(arrays, cfg: RescamConfig, ids, mask, vocabs, seed: int, model: str = "rescam") -> Fit:
    """Step (ii): the core kernel on all lists at once (vmapped over lists and chains), through the
    jitted driver (the same draws as ``numpyro.infer.MCMC``, without its per-call lowering)."""
    return fit(arrays, _with_chains(cfg, cfg.iterative.chains), words=ids, word_mask=mask, vocab_size=len(vocabs[0]),
               seed=seed, driver="scan", model=model)


# --------------------------------------------------------------------------------- (iii)
def list_scores(result: Fit, ids: np.ndarray, selection: str = "eq16", vocabs=None) -> list[float]:
    """I^R (eq. 16) of every list, from its own posterior draws; with ReSCAM+O I^O + I^R (Sec. 4.3).

    ``selection`` ``"types"`` / ``"plugin"`` score by another reading of the mutual information
    (:mod:`~rescam.inference.mutual_information`; ``"types"`` is ReSCAM only and needs ``vocabs``
    to tell words from padding; ``"plugin"`` with ReSCAM+O adds the object words' plug-in MI).
    ``"consensus"`` scores by eq. (16), which :func:`select_list` uses to break ties."""
    if selection not in SELECTION_RULES:
        raise ValueError(f"iterative.selection: {selection!r} is not one of {', '.join(SELECTION_RULES)}")
    if selection == "consensus":
        selection = "eq16"
    if selection == "types" and "C_O" in result.samples:
        raise ValueError("iterative.selection: 'types' is implemented for ReSCAM only; "
                         "ReSCAM+O selects by 'eq16' (I^O + I^R) or 'plugin'")
    scores = []
    for k in range(ids.shape[0]):
        s, _ = draws(result, k)
        if selection == "types":
            real = np.array([not str(w).startswith(PAD_PREFIX) for w in vocabs[k]])
            score = type_mutual_information(s["C"], s["phi"], real)
        elif selection == "plugin":
            score = plugin_mutual_information(s["C"], s["z"], ids[k], s["phi"].shape[-1])
        else:
            score = mutual_information(s["C"], s["z"], s["phi"], ids[k])
        if "C_O" in s:      # ReSCAM+O: + I^O, read the same way as I^R
            score += (object_plugin_mutual_information(s["C_O"], s["z_O"], s["z"], ids[k], s["phi_O"].shape[-1])
                      if selection == "plugin" else
                      object_mutual_information(s["C_O"], s["z_O"], s["z"], s["phi_O"], ids[k]))
        scores.append(score)
    return scores


def select_list(result: Fit, ids: np.ndarray, vocabs, scores, selection: str = "eq16",
                objects: bool = False, weight: float = 0.0) -> tuple[int, list[float] | None]:
    """The selected list: the largest score, or with ``"consensus"`` the list whose scenes' location
    (and with ReSCAM+O object) words agree most with the other lists' (weighed by exp(``weight`` x
    score), equally at 0), ``scores`` breaking ties.
    Returns the index and, for ``"consensus"``, every list's agreement."""
    if selection != "consensus" or ids.shape[0] == 1:
        return int(np.argmax(scores)), None
    K = ids.shape[0]
    word_sets = [[scene_location_words(result, k, ids, vocabs[k]) for k in range(K)]]
    if objects:
        word_sets.append([scene_location_words(result, k, ids, vocabs[k], "z_O") for k in range(K)])
    agreement = consensus_scores(*word_sets, scores=scores, weight=weight)
    return select_by_consensus(agreement, scores), [float(a) for a in agreement]


def scene_location_words(result: Fit, k: int, ids: np.ndarray, vocab, site: str = "z") -> list[str]:
    """Per scene, the most frequent location word w_{n z_n} over the draws of list k (``site``
    ``"z_O"``: the object word w_{n z^O_n})."""
    s, _ = draws(result, k)
    w = location_word_ids(ids[k], s[site])                # [D, N]
    return [vocab[Counter(w[:, n].tolist()).most_common(1)[0][0]] for n in range(w.shape[1])]


# --------------------------------------------------------------------------------- (iv)
def update_lm(sentences, location_words, cfg: RescamConfig, method: Method, object_words=None):
    """Sec. 3.3.4: an n-gram over the selected list; with ``class_lm`` the location words form
    one class and every other word its own; ReSCAM+O puts the object words in a class of their
    own too (Sec. 4.3; a word that is both stays a location word).  Every syllable stays in the
    vocabulary, so the next recognition can still spell words the lists have not found."""
    lexicon_words = sorted({w for u in sentences for w in u})
    vocab = sorted(set(build_lexicon(lexicon_words)))
    classes = None
    if method.class_lm:
        classes = {w: OBJECT_CLASS for w in set(object_words or ())}
        classes.update({w: LOCATION_CLASS for w in set(location_words)})
    return lm_from_config(cfg.recognition, sentences, vocab=vocab, word_to_class=classes), lexicon_words


def pooled_corpus(result: Fit, ids: np.ndarray, vocabs, word_lists, method: Method, chosen=None,
                  unglue: int = 0, partition: str = "vi", scope: str = "list", objects: int = 0):
    """``iterative.final_lm = "lists"``: the K lists of the last iteration as one corpus for the
    final LM, each list with its own location (and object) words: ``(sentences, location words,
    object words, K)`` of K x N scenes.  Not in the paper, whose final LM is the selected list's alone
    (Fig. 4C): pooling reads the K chains of the segmenter as K draws of one posterior and gives
    the final recognition their average LM, so a word form that only some lists hold stays in the
    lexicon and the LM weighs it by how many hold it.

    ``chosen``: the indices of the lists to pool (default all; ``[k]`` is the selected list's
    corpus).  ``unglue`` > 0 (``iterative.final_unglue``): each list's glued location words split
    first (:func:`rescam.inference.glue.split_glued`, concepts from its ``partition`` estimate), with
    the free words of each list or, ``scope = "lists"``, of any chosen list.  ``objects`` > 0
    (``iterative.final_object_words``, ReSCAM+O): then each list's object words cut in two joined
    and glued ones split, by the categories of C^O (:func:`rescam.inference.glue.merge_split`)."""
    chosen = list(range(len(word_lists)) if chosen is None else chosen)
    items = []
    objects = objects if method.objects else 0
    estimate = PARTITION_ESTIMATORS[partition]
    for k in chosen:
        item = {"sentences": [list(u) for u in word_lists[k]], "loc": scene_location_words(result, k, ids, vocabs[k])}
        if method.objects:
            item["obj"] = scene_location_words(result, k, ids, vocabs[k], "z_O")
        s = draws(result, k)[0] if unglue or objects else None    # the draws and the partition
        if unglue:                                                 # estimates only where a step reads them
            item["concepts"] = estimate(s["C"].astype(np.int64))[1]
        if objects:
            item["categories"] = estimate(s["C_O"].astype(np.int64))[1]
        items.append(item)
    if unglue:
        _unglue_items(items, "loc", "concepts", unglue, scope)
    if objects:
        _join_objects(items, objects, scope)
    sentences = [u for it in items for u in it["sentences"]]
    loc = [w for it in items for w in it["loc"]]
    obj = [w for it in items for w in it["obj"]] if method.objects else None
    return sentences, loc, obj, len(chosen)


def _pooled_free(items, key: str, m: int, scope: str):
    """``(free words, min_count)`` for :func:`split_glued`: with ``scope`` "lists" the union of
    every list's ``free_words`` over its ``key`` blocks and a rest said by ``m`` scenes; else
    ``(None, 0)``, each list's own free words and any rest (the rule of ``final_unglue`` alone)."""
    if scope != "lists":
        return None, 0
    return set().union(*(free_words(it["sentences"], it[key], m) for it in items)), m


def _unglue_items(items, words: str, blocks: str, m: int, scope: str) -> None:
    """Each item's glued ``words`` split by its ``blocks`` (:func:`split_glued`), in place."""
    free, min_count = _pooled_free(items, blocks, m, scope)
    for it in items:
        it["sentences"], it[words], _ = split_glued(it["sentences"], it[words], it[blocks], m, free, min_count)


def _join_objects(items, m: int, scope: str) -> None:
    """Each item's object words cut in two joined, then glued ones split (by categories), in place."""
    free, _ = _pooled_free(items, "categories", m, scope)
    for it in items:
        it["sentences"], it["obj"], _ = merge_split(it["sentences"], it["obj"], it["categories"], m, free,
                                                    exclude=set(it["loc"]))
        # a stray rest said once is no object word ('rii' of 'rii Nno'): min_count m in any scope
        it["sentences"], it["obj"], _ = split_glued(it["sentences"], it["obj"], it["categories"], m, free, m)


# --------------------------------------------------------------------------------- the loop
def _iteration_record(g, result, scores, k, vocab, lists, loc_words, obj_words, arrays, cfg, seconds,
                      agreement=None):
    from rescam.evaluation.metrics import adjusted_rand

    s, _ = draws(result, k)
    est = point_estimate(s, vocab, cfg.estimate.partition)
    ari = (adjusted_rand(arrays.true_concept, est.partition)
           if np.any(arrays.true_concept >= 0) else None)
    return Iteration(
        iteration=g, mutual_information=[float(x) for x in scores], selected=k,
        lexicon=sorted(lists.lexicon(k)), location_words=loc_words, object_words=obj_words,
        concept_words=list(est.location_words),
        concept_angles_deg=[float(np.degrees(a) % 360) for a in est.nu],
        n_concepts=est.n_concepts, ari=None if ari is None else float(ari),
        sentences=[list(u) for u in lists.words[k]], seconds=seconds, consensus=agreement)


def run_algorithm1(scene_set: SceneSet, cfg: RescamConfig, method: str | Method = "rescam", *,
                   seed: int | None = None, data_seed: int | None = None, base_dir=None,
                   progress: bool = False, on_iteration=None, on_lists=None,
                   on_segmented=None) -> Algorithm1Result:
    """Algorithm 1 on a scene set with the given method of Table 9 (see the module docstring).

    ``seed`` (default ``inference.seed``) seeds the segmenter and the kernel, ``data_seed``
    (default ``seed``) the simulated recognizer's lattices; the same seeds give the same result.
    ``on_iteration(Iteration)`` is called after each pass; ``on_lists(g, fit, ids, vocabs,
    scores, k)`` after step (iii) with the fit of all K lists, their padded word ids and
    vocabularies, their I^R and the selected index (what ``experiments/list_selection.py``
    inspects); ``on_segmented(g, segmenter)`` after step (i)'s sweeps, with the segmenter whose K
    chains hold the K lists of iteration g (what ``experiments/fragment_posterior.py --cell`` scores;
    it must leave the segmenter as it found it). None of them changes the result.
    """
    from rescam.learn import learn

    method = get_method(method)
    seed = cfg.inference.seed if seed is None else int(seed)
    if method.given_words:
        return Algorithm1Result(method, [], learn(scene_set, cfg, seed=seed), None)
    arrays = scene_set.to_arrays()
    timer = _Timer()
    with timer("recognition"):
        phon = phoneme_lattices(scene_set, cfg, seed=seed if data_seed is None else int(data_seed),
                                base_dir=base_dir)
    n_lists = cfg.segmentation.lists if method.mutual_information else 1
    seg = make_segmenter(cfg, units="syllable", lists=n_lists, seed=seed)
    lm, lexicon_words, history = None, (), []
    sentences, n_pooled = (), 1            # G = 0: the final recognition has the syllables only
    G = cfg.iterative.iterations
    bar = _progress(G, method, progress)
    for g in range(1, G + 1):
        with timer("recognition"):      # (i) recognition + lattice conversion; segmentation below
            lexicon, recs = recognize_lattices(phon, cfg, lm, lexicon_words)
            syllables = [word_to_syllable_lattice(r.word_lattice, lexicon) for r in recs]
        with timer("segmentation"):
            # the lattice scores (acoustic + LM, divided over the syllables) weigh the paths
            seg.settings = dataclasses.replace(seg.settings, lm_scale=cfg.iterative.segmentation_lm_scale)
            seg.set_corpus(syllables)
            seg.run()
            lists = seg.lists()
        if on_segmented is not None:     # outside the timer: a diagnostic's time is not the trial's
            on_segmented(g, seg)
        with timer("concept_learning"):  # (ii)
            ids, mask, vocabs = padded_arrays(lists.words, cfg)
            result = learn_concepts(arrays, cfg, ids, mask, vocabs, seed=seed + g, model=method.model)
        with timer("mi_lm"):             # (iii) + (iv)
            scores = list_scores(result, ids, cfg.iterative.selection, vocabs)
            k, agreement = select_list(result, ids, vocabs, scores, cfg.iterative.selection, method.objects,
                                       cfg.iterative.consensus_weight)
            if on_lists is not None:
                on_lists(g, result, ids, vocabs, scores, k)
            loc_words = scene_location_words(result, k, ids, vocabs[k])
            obj_words = scene_location_words(result, k, ids, vocabs[k], "z_O") if method.objects else None
            sentences, lm_loc, lm_obj, n_pooled = lists.words[k], loc_words, obj_words, 1
            it = cfg.iterative
            if g == G and (it.final_lm == "lists" or it.final_unglue or it.final_object_words):
                # the last LM serves the final only
                sentences, lm_loc, lm_obj, n_pooled = pooled_corpus(
                    result, ids, vocabs, lists.words, method, None if it.final_lm == "lists" else [k],
                    it.final_unglue, cfg.estimate.partition, it.final_unglue_scope, it.final_object_words)
            lm, lexicon_words = update_lm(sentences, lm_loc, cfg, method, lm_obj)
            record = _iteration_record(g, result, scores, k, vocabs[k], lists, loc_words, obj_words, arrays, cfg,
                                       timer.take(), agreement)
        history.append(record)
        if on_iteration is not None:
            on_iteration(record)
        if bar is not None:
            bar.set_postfix(words=" ".join(record.concept_words[:6]))
            bar.update(1)
    if bar is not None:
        bar.close()
    final, final_words = final_iteration(phon, arrays, scene_set, cfg, method, lm, lexicon_words, sentences,
                                         n_pooled, seed, timer)
    return Algorithm1Result(method, history, final, final_words, dict(timer.total))


def final_iteration(phon, arrays, scene_set: SceneSet, cfg: RescamConfig, method: Method, lm, lexicon_words,
                    sentences=(), lists: int = 1, seed: int = 0, timer=None):
    """The final iteration (Fig. 4C): word sequences by recognition only with LM ``lm`` over
    ``lexicon_words`` (:func:`update_lm` of the selected list of iteration G, or of
    :func:`pooled_corpus` with its ``lists``; None and (): the syllables only), then concept
    learning on them.  ``sentences``: the LM's corpus, for the final channel's variants.  Returns
    ``(LearnResult, word sequences)``."""
    from rescam.learn import learn_arrays, true_concepts

    timer = timer or _Timer()
    with timer("recognition"):
        final_words = recognize_words(phon, cfg, lm, lexicon_words, sentences, lists)
    with timer("concept_learning"):
        ids, mask, vocabs = padded_arrays([final_words], cfg)
        final_arrays = dataclasses.replace(arrays, words=ids[0], word_mask=mask[0], vocab=vocabs[0])
        final = learn_arrays(final_arrays, _with_chains(cfg, cfg.iterative.final_chains),
                             true_concepts(scene_set, arrays), seed=seed, method=method.name, driver="scan",
                             model=method.model)
    return final, final_words


def _progress(total: int, method: Method, on: bool):
    if not on or total == 0:
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=f"Algorithm 1 ({method.label})", unit="iter")
