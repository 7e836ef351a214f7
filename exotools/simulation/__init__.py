"""The closed-loop walking simulation: diagram, runs, summaries and figures."""
