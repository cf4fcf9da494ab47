"""llmscaffold.backends: LLM access through LiteLLM, the embedded local model, fakes."""
