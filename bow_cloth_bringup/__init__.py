"""bow_cloth_bringup: the system as a whole, the ``bow-cloth`` command.

The co-transport run (:mod:`~bow_cloth_bringup.cotransport`: the graph in :mod:`~bow_cloth_bringup.graph`,
its evaluation in :mod:`~bow_cloth_bringup.metrics`, :mod:`~bow_cloth_bringup.recording` and
:mod:`~bow_cloth_bringup.run_plots`), the results and reliability pages, fault injection
(:mod:`~bow_cloth_bringup.faults`, :mod:`~bow_cloth_bringup.fault_suite`), the benchmarks
(:mod:`~bow_cloth_bringup.bench`), the bring-up demo and the bring-up check of a fake or real robot. It has
no node of its own: it starts the other packages' nodes, and nothing imports it.
"""
