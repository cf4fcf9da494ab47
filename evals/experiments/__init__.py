"""The paper's experiments: run metrics, reach of the random baseline, the paper's figures, reproduce, demo."""
