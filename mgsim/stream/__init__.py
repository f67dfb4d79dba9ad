"""Streaming runs: the results file written while the engine advances, in bounded memory.

A streamed run (``outputs.stream``, :func:`mgsim.stream.run.stream_run`) keeps no sample
after its chunk is done. Each chunk of closed-loop states is turned into

* the stored outputs (every ``output_stride``-th sample), written to the results file in
  whole chunks of its datasets (:mod:`mgsim.stream.writer`);
* the metric signals at every control sample, written to a scratch file beside the results
  file (:mod:`mgsim.stream.scratch`), from which the metrics are computed after the run in
  two passes over chunks of samples (:mod:`mgsim.stream.reduce`): the same numbers as a run
  held in memory, bit for bit;
* the relays' integrals (:mod:`mgsim.protection`);
* the largest step of every plant state in each window of the last stretch, for the
  divergence check (:mod:`mgsim.stream.growth`).

Memory is then bounded by the chunk sizes, not by the horizon.
"""
