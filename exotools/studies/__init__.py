"""Studies: TOML files of simulation cases, run in parallel (locally or on Dask), compared,
published into results/ and judged against the paper's claims."""
