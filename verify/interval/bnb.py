r"""One best-first branch and bound over arrays of boxes, shared by the gain and e-decay searches.

A search is described by a frozen :class:`Problem`: four vectorized hooks over a batch of
boxes (rows of a float array, whatever their columns mean) and a per-box array of bound
values (also rows).  The driver :func:`best_first` owns the loop; the problem owns the
meaning of a box, its sound bound and its incumbent (the best value sampled so far, kept by
the hooks themselves).

Loop (:func:`best_first`)::

    leaves <- evaluate(initial)
    repeat
        move the leaves that final() marks to the finished set
        if no open leaf is left: converged, stop
        if the boxes evaluated reach max_boxes: stop (budget: work, never seconds)
        split the batch leaves with the smallest key(); evaluate the children

Soundness is the problem's: ``evaluate`` must return a sound bound for every box it keeps
and drop only boxes that provably hold no point of the domain, and ``split`` must cover its
parent.  Then the finished and the open leaves together cover the domain, and the extreme of
their bounds is sound whatever the budget; :class:`Search` hands both back.

:func:`contradicts` is the shared falsify-then-``failed`` epilogue: a value found at an explicit
state beyond the proven bound (by more than the stated tolerance) means the certificate is wrong.
"""

from __future__ import annotations

import base64
import zlib
from dataclasses import dataclass
from typing import Callable

import numpy as np

__all__ = ["Problem", "Search", "Tree", "LEAF", "SPLIT", "TREE_ENCODING", "best_first", "decode_tree", "tree_to_dict",
           "tree_from_dict", "contradicts"]


@dataclass(frozen=True)
class Problem:
    """A branch-and-bound problem as four vectorized hooks.

    Attributes
    ----------
    evaluate : callable
        ``evaluate(boxes (k, d)) -> (codes (k,) uint8, values (j, c), evaluated)``: ``codes``
        is :data:`LEAF` (0) for each box kept and bounded, else the problem's reason for
        dropping it (1 ... ``SPLIT - 1``) (a box that provably holds no point of the domain, or none that matters);
        ``values`` has one row per kept box (a sound bound); the hook also updates the
        problem's incumbent from samples; ``evaluated`` is the work counted against the budget.
    final : callable
        ``final(boxes, values) -> mask (k,)``: the leaves that need no further split (at the
        current incumbent).
    key : callable
        ``key(boxes, values) -> (k,)``: the ``batch`` leaves with the smallest keys are split first.
    split : callable
        ``split(boxes (m, d), values (m, c)) -> (children (f*m, d), codes (m,) uint8)``: ``f``
        children per parent covering it, child-major (all first children, then all second
        ones, ...), and each parent's split code (``>= SPLIT``).
    inherit : callable or None
        ``inherit(values (m, c), codes (m,)) -> values (f*m, c)``: estimated values of the
        children (child-major) before they are evaluated, for :func:`best_first`'s deep rounds
        (``None``: no deep rounds).
    prune : callable or None
        ``prune(boxes (m, d)) -> mask (m,)``: exactly the boxes ``evaluate`` keeps (code
        :data:`LEAF`); in a deep round only those are split again (``None``: no deep rounds).
    """

    evaluate: Callable
    final: Callable
    key: Callable
    split: Callable
    inherit: Callable | None = None
    prune: Callable | None = None


#: Node code of a leaf (kept and bounded, never split) in :attr:`Search.tree`; drop reasons
#: are 1 ... ``SPLIT - 1``; split codes are ``SPLIT`` and above.
LEAF = 0
SPLIT = 8


@dataclass(frozen=True)
class Tree:
    """The bisection tree of a search: every evaluated box is a node; breadth-first order.

    The nodes of each depth follow those of the previous one; children follow the order of
    their parents, each parent's children in split order.  With the roots and the split rule
    this determines every box (:func:`decode_tree`).

    Attributes
    ----------
    codes : numpy.ndarray of uint8, shape (n,)
        :data:`LEAF`, a drop reason or a split code (:class:`Problem`), breadth-first.
    roots : numpy.ndarray, shape (r, d)
        The initial boxes, in order (the first ``r`` nodes).
    fanout : int
        Children per split.
    """

    codes: np.ndarray
    roots: np.ndarray
    fanout: int


@dataclass(frozen=True)
class Search:
    """What :func:`best_first` returns: the leaves, finished and open, the tree and the work done.

    Attributes
    ----------
    boxes, values : numpy.ndarray, shapes (n, d), (n, c)
        Every leaf: the finished ones first (in the order they finished), then the open ones.
    finished : int
        The first ``finished`` leaves are finished; the rest were open when the search stopped.
    evaluated : int
        Work done (the sum of ``evaluate``'s counts).
    iterations : int
        Split rounds.
    converged : bool
        True when no open leaf is left (else the budget ran out).
    tree : Tree
        Every box evaluated, as a bisection tree.
    """

    boxes: np.ndarray
    values: np.ndarray
    finished: int
    evaluated: int
    iterations: int
    converged: bool
    tree: Tree


class _Nodes:
    """Node bookkeeping of :func:`best_first`: codes, parents, children (creation order)."""

    def __init__(self, roots: np.ndarray):
        self.roots = roots
        self.codes, self.first, self.stride = [], [], []
        self.n = 0
        self.fanout = 0

    def add(self, codes) -> np.ndarray:
        """Append nodes with these codes; return their ids."""
        ids = np.arange(self.n, self.n + len(codes))
        self.n += len(codes)
        self.codes.append(np.asarray(codes, dtype=np.uint8))
        self.first.append(np.full(len(codes), -1, dtype=np.int64))
        self.stride.append(np.zeros(len(codes), dtype=np.int64))
        return ids

    def tree(self, splits) -> Tree:
        """Return the breadth-first tree from ``splits``: ``(parent ids, codes, first child id, fanout)`` per round."""
        codes = np.concatenate(self.codes) if self.codes else np.zeros(0, np.uint8)
        first = np.concatenate(self.first) if self.first else np.zeros(0, np.int64)
        stride = np.concatenate(self.stride) if self.stride else np.zeros(0, np.int64)
        for ids, pcodes, base, f in splits:
            codes[ids] = pcodes
            first[ids] = base + np.arange(ids.size)
            stride[ids] = ids.size
            self.fanout = f
        order, level = [], np.arange(self.roots.shape[0])
        while level.size:
            order.append(level)
            par = level[first[level] >= 0]
            level = (first[par][:, None] + np.arange(self.fanout)[None, :] * stride[par][:, None]).ravel()
        order = np.concatenate(order) if order else np.zeros(0, np.int64)
        return Tree(codes=codes[order], roots=self.roots, fanout=int(self.fanout))


def _levels(problem: Problem, m: int, round_boxes: int) -> int:
    """Levels of a round that splits ``m`` leaves: deeper (at most 3) while it would evaluate fewer than ``round_boxes``."""
    if problem.inherit is None or problem.prune is None:
        return 1
    levels = 1
    while levels < 3 and m * (2 ** (levels + 1) - 2) < round_boxes:
        levels += 1
    return levels


def _layers(problem: Problem, parents, pvals, levels: int):
    """Return the children of ``parents`` over ``levels`` levels: each kept child (:attr:`Problem.prune`) split again."""
    layers, codes_of, kept_of = [], [], []
    cur, cvals = parents, pvals
    for level in range(levels):
        kids, pcodes = problem.split(cur, cvals)
        layers.append(kids)
        codes_of.append(pcodes)
        if level + 1 < levels:
            keep = np.asarray(problem.prune(kids), dtype=bool)
            kept_of.append(keep)
            cvals = problem.inherit(cvals, pcodes)[keep]
            cur = kids[keep]
    return layers, codes_of, kept_of


def _expand(problem: Problem, nodes: _Nodes, splits: list, parents, pvals, pids, levels: int):
    """Split ``parents`` ``levels`` times (kept children split again before any bound), evaluate all at once.

    Returns the new leaves (the kept boxes of the last level), their values and node ids, and the work.

    Raises
    ------
    ValueError
        ``evaluate`` dropped a box that ``prune`` kept (the tree would not match the work).
    """
    layers, codes_of, kept_of = _layers(problem, parents, pvals, levels)
    allb = np.concatenate(layers) if levels > 1 else layers[0]
    kcodes, kvals, n = problem.evaluate(allb)
    base, prev = nodes.n, pids
    all_ids = nodes.add(kcodes)
    at = 0
    for j, (kids, pcodes) in enumerate(zip(layers, codes_of)):
        if prev.size == 0:  # prune dropped every box of the layer above: the layers below are empty
            break
        splits.append((prev, pcodes, base + at, kids.shape[0] // prev.size))
        if j < len(kept_of):
            if np.any(kcodes[at:at + kids.shape[0]][kept_of[j]] != LEAF):
                raise ValueError("evaluate dropped a box that prune kept")
            prev = all_ids[at:at + kids.shape[0]][kept_of[j]]
        at += kids.shape[0]
    kept = kcodes == LEAF
    last = np.zeros(allb.shape[0], dtype=bool)
    last[allb.shape[0] - layers[-1].shape[0]:] = True
    return allb[kept & last], kvals[last[kept]], all_ids[kept & last], n


def best_first(problem: Problem, initial: np.ndarray, *, max_boxes: int, batch: int, round_boxes: int = 0) -> Search:
    """Run the best-first loop of :class:`Problem` from the ``initial`` boxes.

    Parameters
    ----------
    problem : Problem
    initial : numpy.ndarray, shape (k, d)
        The initial cover (evaluated first).
    max_boxes : int, keyword-only
        Work budget: the loop stops at the first round that starts with at least this much
        work done.
    batch : int, keyword-only
        Leaves split per round.
    round_boxes : int, keyword-only
        Deep rounds (with :attr:`Problem.inherit` and :attr:`Problem.prune`): while a round
        would evaluate fewer than this many boxes, the kept children are split again before
        the evaluation (at most three levels); every box split this way is still an evaluated
        (and counted) node of the tree, its bound replaced by its split, so the leaves still
        cover every kept box and the work counts the tree's kept nodes.  Each round's evaluation has a fixed cost (one run of the
        vectorized pipeline), so fewer, larger rounds cost less.  0: one level per round.

    Returns
    -------
    Search

    Examples
    --------
    Bisect ``[0, 1]`` until every piece is shorter than 0.1 (the bound: the width):

    >>> def halves(b, v):
    ...     m = b.mean(axis=1)
    ...     return np.concatenate([np.c_[b[:, 0], m], np.c_[m, b[:, 1]]]), np.full(len(b), SPLIT, np.uint8)
    >>> p = Problem(evaluate=lambda b: (np.zeros(len(b), np.uint8), b[:, 1:] - b[:, :1], len(b)),
    ...             final=lambda b, v: v[:, 0] < 0.1, key=lambda b, v: -v[:, 0], split=halves)
    >>> s = best_first(p, np.array([[0.0, 1.0]]), max_boxes=100, batch=4)
    >>> s.converged, s.finished, s.evaluated, float(s.boxes[:, 1].max() - s.boxes[:, 0].min())
    (True, 16, 31, 1.0)
    >>> s.tree.codes.tolist() == [SPLIT] * 15 + [LEAF] * 16
    True
    """
    nodes = _Nodes(np.asarray(initial))
    codes, values, evaluated = problem.evaluate(initial)
    ids = nodes.add(codes)
    boxes, ids = initial[codes == LEAF], ids[codes == LEAF]
    done_b, done_v, splits = [], [], []
    iterations = 0
    converged = False
    while True:
        fin = problem.final(boxes, values)
        if np.any(fin):
            done_b.append(boxes[fin])
            done_v.append(values[fin])
            boxes, values, ids = boxes[~fin], values[~fin], ids[~fin]
        if boxes.shape[0] == 0:
            converged = True
            break
        if evaluated >= max_boxes:
            break
        iterations += 1
        m = min(batch, boxes.shape[0])
        sel = np.argpartition(problem.key(boxes, values), m - 1)[:m] if m < boxes.shape[0] else np.arange(m)
        rest = np.ones(boxes.shape[0], dtype=bool)
        rest[sel] = False
        kids, kvals, kids_ids, n = _expand(problem, nodes, splits, boxes[sel], values[sel], ids[sel],
                                           _levels(problem, m, round_boxes))
        evaluated += n
        boxes = np.concatenate([boxes[rest], kids])
        values = np.concatenate([values[rest], kvals])
        ids = np.concatenate([ids[rest], kids_ids])
    finished = int(sum(b.shape[0] for b in done_b))
    return Search(boxes=np.concatenate(done_b + [boxes]), values=np.concatenate(done_v + [values]),
                  finished=finished, evaluated=int(evaluated), iterations=iterations, converged=converged,
                  tree=nodes.tree(splits))


def decode_tree(tree: Tree, split) -> tuple[np.ndarray, np.ndarray]:
    """Rebuild every box of a :class:`Tree` from its roots and a split rule.

    Parameters
    ----------
    tree : Tree
    split : callable
        ``split(boxes (m, d), codes (m,)) -> children (f*m, d)``, child-major, as the search split.

    Returns
    -------
    boxes : numpy.ndarray, shape (n, d)
        Every node's box, breadth-first (the order of ``tree.codes``).
    codes : numpy.ndarray of uint8, shape (n,)

    Raises
    ------
    ValueError
        The codes do not describe a tree over these roots (too few or too many).

    Examples
    --------
    >>> t = Tree(codes=np.array([SPLIT, LEAF, SPLIT, LEAF, LEAF], np.uint8), roots=np.array([[0.0, 1.0]]), fanout=2)
    >>> halve = lambda b, c: np.concatenate([np.c_[b[:, 0], b.mean(1)], np.c_[b.mean(1), b[:, 1]]])
    >>> decode_tree(t, halve)[0].tolist()
    [[0.0, 1.0], [0.0, 0.5], [0.5, 1.0], [0.5, 0.75], [0.75, 1.0]]
    """
    codes = np.asarray(tree.codes, dtype=np.uint8)
    out, level, at = [], np.asarray(tree.roots, dtype=float), 0
    while level.shape[0]:
        if at + level.shape[0] > codes.size:
            raise ValueError(f"tree codes end after {codes.size} nodes, inside depth {len(out)}")
        c = codes[at:at + level.shape[0]]
        out.append(level)
        at += level.shape[0]
        is_split = c >= SPLIT
        par = level[is_split]
        if par.shape[0] == 0:
            break
        kids = split(par, c[is_split])
        m, f = par.shape[0], kids.shape[0] // par.shape[0]
        level = kids.reshape(f, m, -1).transpose(1, 0, 2).reshape(m * f, -1)
    if at != codes.size:
        raise ValueError(f"{codes.size - at} tree codes left over after the last depth")
    return np.concatenate(out) if out else np.zeros((0, tree.roots.shape[1])), codes


#: The ``encoding`` of :func:`tree_to_dict`'s plain data.
TREE_ENCODING = ("codes: uint8 per node, breadth-first, zlib, base64; roots: float64 little-endian, "
                 "row-major (root_shape), zlib, base64")


def _pack(raw: bytes) -> str:
    return base64.b64encode(zlib.compress(raw, 9)).decode("ascii")


def _unpack(text: str) -> bytes:
    return zlib.decompress(base64.b64decode(text.encode("ascii"), validate=True))


def tree_to_dict(tree: Tree) -> dict:
    """Return a :class:`Tree` as compact, deterministic plain data.

    ``{"encoding", "nodes", "fanout", "root_shape": [r, d], "codes", "roots"}``: ``codes`` one
    byte per node in breadth-first order, ``roots`` the root boxes as float64 little-endian,
    each zlib-compressed (level 9) and base64-encoded (:data:`TREE_ENCODING`).

    Parameters
    ----------
    tree : Tree

    Returns
    -------
    dict

    Examples
    --------
    >>> t = Tree(codes=np.array([SPLIT, LEAF, 1], np.uint8), roots=np.array([[0.0, 1.0]]), fanout=2)
    >>> d = tree_to_dict(t)
    >>> d["nodes"], d["root_shape"], tree_from_dict(d).codes.tolist()
    (3, [1, 2], [8, 0, 1])
    """
    roots = np.ascontiguousarray(tree.roots, dtype="<f8")
    return {"encoding": TREE_ENCODING, "nodes": int(tree.codes.size), "fanout": int(tree.fanout),
            "root_shape": [int(n) for n in roots.shape], "codes": _pack(np.asarray(tree.codes, np.uint8).tobytes()),
            "roots": _pack(roots.tobytes())}


def tree_from_dict(doc: dict) -> Tree:
    """Return the :class:`Tree` of :func:`tree_to_dict`'s plain data.

    Parameters
    ----------
    doc : dict

    Returns
    -------
    Tree

    Raises
    ------
    ValueError
        Another encoding, or sizes that do not match.
    """
    if doc.get("encoding") != TREE_ENCODING:
        raise ValueError(f"unknown tree encoding {doc.get('encoding')!r}")
    codes = np.frombuffer(_unpack(doc["codes"]), dtype=np.uint8)
    shape = tuple(int(n) for n in doc["root_shape"])
    roots = np.frombuffer(_unpack(doc["roots"]), dtype="<f8").astype(float)
    if codes.size != int(doc["nodes"]) or roots.size != int(np.prod(shape)):
        raise ValueError("tree sizes do not match their data")
    return Tree(codes=codes.copy(), roots=roots.reshape(shape), fanout=int(doc["fanout"]))


def contradicts(found, bound, *, upper: bool, rtol: float, atol: float = 0.0):
    """Whether a value found at an explicit state lies beyond the proven ``bound`` (the certificate is wrong).

    Parameters
    ----------
    found, bound : float or numpy.ndarray
        The falsifier's value and the proven bound (broadcast).
    upper : bool, keyword-only
        ``bound`` is an upper bound of a supremum (``found > bound + rtol*|bound| + atol``
        contradicts it) or, when False, a lower bound of an infimum
        (``found < bound*(1 - rtol) - atol``).
    rtol, atol : float, keyword-only
        Tolerances for the floating-point evaluation of ``found``.

    Returns
    -------
    bool or numpy.ndarray of bool

    Examples
    --------
    >>> contradicts(1.0 + 1e-12, 1.0, upper=True, rtol=1e-9), contradicts(1.1, 1.0, upper=True, rtol=1e-9)
    (False, True)
    >>> contradicts(np.array([0.5, 0.99999]), 1.0, upper=False, rtol=1e-3).tolist()
    [True, False]
    """
    if upper:
        return found > bound + rtol * abs(bound) + atol
    return found < bound * (1.0 - rtol) - atol
