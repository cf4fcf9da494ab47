"""llmscaffold.evals: paper experiments, frozen-state benchmarks, metrics, plots, reports."""
