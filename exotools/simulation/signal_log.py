"""Every logged signal of a run through one Drake log sink.

One VectorLogSink behind one Multiplexer costs a closed-loop tick less than a sink per signal
(benchmarks/simulation.py); the run reads the signals back by name.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import Context, DiagramBuilder, OutputPort
from pydrake.systems.primitives import LogVectorOutput, Multiplexer, VectorLogSink


@dataclass(frozen=True)
class SignalLog:
    """The sink and where each named signal sits in its samples."""

    sink: VectorLogSink
    layout: dict[str, slice]

    @classmethod
    def add_to(
        cls, builder: DiagramBuilder, sources: dict[str, OutputPort], period: float
    ) -> SignalLog:
        """Log every port of `sources` every `period` s, through one sink."""
        sizes = [port.size() for port in sources.values()]
        mux = builder.AddNamedSystem("logged_signals", Multiplexer(sizes))
        layout, start = {}, 0
        for k, (name, port) in enumerate(sources.items()):
            builder.Connect(port, mux.get_input_port(k))
            layout[name] = slice(start, start + sizes[k])
            start += sizes[k]
        sink = LogVectorOutput(mux.get_output_port(), builder, period)
        sink.set_name("log")
        return cls(sink, layout)

    def read(self, root_context: Context) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """name -> (sample times, samples (N, size)) of the run in `root_context`."""
        log = self.sink.FindLog(root_context)
        times, data = np.array(log.sample_times()), np.array(log.data()).T
        return {name: (times, data[:, where]) for name, where in self.layout.items()}

    def __contains__(self, name: str) -> bool:
        """Whether the run logs the signal `name`."""
        return name in self.layout
