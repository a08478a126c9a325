"""The steady bound made tight: the merged edges of every loop faster than the fastest cycle known are given their
exact states, until no loop is faster than that cycle by more than a tolerance, or one that is turns out real.

The merged graph (:mod:`glasstwin.runs.steady`) bounds every schedule, but a merged edge lands on a state that
dominates the one its action reaches, so a loop through merged edges may gain a little at every lap, a loop no
schedule runs (``three_step``: 45.20 s a glass against the 46.40 s of its best cycle found). This is
counterexample-guided refinement of that abstraction:

* **A trial rate.** ``known`` is a rate some schedule keeps: the best lossless rule's, or a cycle found below.
  The trial is ``known x (1 + tolerance)``, and the potentials settle at it or show loops of best edges faster
  than it (:func:`~glasstwin.runs.steady.settle`).
* **Settled: proven.** No loop of the graph is faster than the trial, so no schedule keeps a faster cycle, and
  with the settled potentials h no schedule delivers more from the empty cell by T than ``trial x T + h(empty)``:
  the graph is still one in which every schedule has a path that delivers no fewer glasses in no more time.
* **A loop of exact edges** is a cycle the cell runs from a state it reaches: ``known`` rises to its ratio.
* **A loop through merged edges** may be the merge's doing: each merged edge on it is pointed at the exact state
  its action reaches (a node of its own where none holds it yet, expanded with the usual merge,
  :meth:`~glasstwin.runs.steady.GraphBuilder.add_exact`). The exact state is dominated by the node the edge was
  merged into, so every path of the new graph is matched by one of the old that delivers no fewer glasses in no more time: it
  stays a bound, and the loop that was too fast is gone.

Each round splits every merged edge of every loop found, so rounds are few where many loops share a figment.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from glasstwin.errors import GlasstwinError
from glasstwin.runs.steady import GraphBuilder, settle

TOLERANCE = 1e-3  # the trial rate's share above the fastest known: the bound is at most this much looser
EVERY = 16  # sweeps between looks for loops: a round ends soon after a loop shows


def refine(
    builder: GraphBuilder,
    known_rate_per_s: float,
    tolerance: float = TOLERANCE,
    max_states: int = 2_000_000,
    progress: Callable[[int, int, float], None] | None = None,
) -> dict:
    """Split merged edges until no loop of ``builder``'s graph is faster than the fastest known rate x (1 +
    ``tolerance``) (module docstring). ``known_rate_per_s`` is a rate some schedule keeps, in glasses a second.

    Returns ``rate_per_s`` (the trial that settled: the bound), ``known_rate_per_s`` (a rate some schedule keeps,
    raised by each exact loop found), ``cycle`` (the edges of the fastest exact loop found, empty where none beat
    the start), ``potential`` (the settled potentials), ``rounds`` and ``split`` (edges given their exact states).
    ``progress(round, nodes, known_rate_per_s)`` after each round. Raises where the graph passes ``max_states``."""
    if known_rate_per_s <= 0:
        raise GlasstwinError("the refinement needs a rate some schedule keeps to start from: no lossless rule delivers")
    known, cycle, split, rounds = known_rate_per_s, [], 0, 0
    while True:
        rounds += 1
        graph = builder.graph(closed=True)
        trial = known * (1.0 + tolerance)
        h, loops = settle(graph, trial, every=EVERY)
        if not loops:
            return {"rate_per_s": trial, "known_rate_per_s": known, "cycle": cycle, "potential": h, "rounds": rounds,
                    "split": split, "graph": graph}  # fmt: skip
        real = [loop for loop in loops if graph.exact[loop[1]].all()]
        if real:
            known, cycle = max(real, key=lambda loop: loop[0])
        else:
            merged = np.unique(np.concatenate([np.asarray(edges)[~graph.exact[edges]] for _, edges in loops]))
            split += len(merged)
            fresh = builder.add_exact(merged)
            if not builder.expand(fresh, max_states):
                raise GlasstwinError(
                    f"the refined state graph passed {max_states} states: raise --max-states, or leave out --refine"
                )
        if progress is not None:
            progress(rounds, builder.nodes, known)
