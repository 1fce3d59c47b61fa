"""Force-network measures of a run (paper, section II.B; docs/design.md, "Measures"; docs/science/choices.md).

Lazy, dataset-level entry point:

* :func:`compute` -- ``compute(ds, names=None)``: the measures dataset of a raw run, lazy
  (one dask task per time chunk, numba kernels inside);
* :func:`evaluate` -- the same, computed into memory window by window (memory bounded
  whatever the length of the run; what ``grandata measures`` uses).

Building blocks on single frames or diagrams, for notebooks:

* :func:`force_network`, :func:`differential_force_network` -- FN(t), DFN(t) edge lists;
* :func:`persistence_diagram` -- PD0 of a weighted graph, ``(k, 2)`` of (birth, death);
* :func:`persistence_diagrams` -- PD0(t) for a range of frames, as a ragged table;
* :func:`wasserstein`, :func:`wasserstein_consecutive` -- exact W2 (L-inf ground metric);
* :func:`f_plr`, :func:`percolation_force` -- percolation force of a DFN;
* :func:`broken_contact_force` -- f_bc of two force networks;
* :func:`persim_w1`, :func:`persim_bottleneck`, :func:`plot_persistence_diagram` -- persim
  on superlevel diagrams (fed as (death, birth)): the optional ``w1b0`` / ``bottleneck_b0``
  variants and the drawing of diagrams.

Measure metadata: :data:`REGISTRY` (name -> :class:`Measure`), :data:`DEFAULT_MEASURES`.
"""
from __future__ import annotations

from grandata.lazy import attach

#: public name -> the module that defines it (loaded on first use, PEP 562 / SPEC 1:
#: importing the package, or one light module of it, loads none of the others)
_WHERE: dict[str, str] = {
    "broken_contact_force": "grandata.measures.contacts",
    "MEASURES_SCHEMA": "grandata.measures.core",
    "compute": "grandata.measures.core",
    "default_chunk_frames": "grandata.measures.core",
    "evaluate": "grandata.measures.windowed",
    "ContactValidationError": "grandata.measures.network",
    "differential_force_network": "grandata.measures.network",
    "force_network": "grandata.measures.network",
    "validate_contacts": "grandata.measures.network",
    "f_plr": "grandata.measures.percolation",
    "percolation_force": "grandata.measures.percolation",
    "persim_bottleneck": "grandata.measures.persistence",
    "persim_w1": "grandata.measures.persistence",
    "persistence_diagram": "grandata.measures.persistence",
    "persistence_diagrams": "grandata.measures.persistence",
    "plot_persistence_diagram": "grandata.measures.persistence",
    "DEFAULT_MEASURES": "grandata.measures.registry",
    "REGISTRY": "grandata.measures.registry",
    "Measure": "grandata.measures.registry",
    "wasserstein": "grandata.measures.optimal_transport",
    "wasserstein_consecutive": "grandata.measures.optimal_transport",
}

__all__ = [
    "compute",
    "evaluate",
    "persistence_diagram",
    "persistence_diagrams",
    "wasserstein",
    "wasserstein_consecutive",
    "force_network",
    "differential_force_network",
    "validate_contacts",
    "ContactValidationError",
    "f_plr",
    "percolation_force",
    "broken_contact_force",
    "persim_w1",
    "persim_bottleneck",
    "plot_persistence_diagram",
    "REGISTRY",
    "DEFAULT_MEASURES",
    "Measure",
    "MEASURES_SCHEMA",
    "default_chunk_frames",
]


__getattr__, __dir__ = attach(__name__, _WHERE)
