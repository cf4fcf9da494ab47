"""llmscaffold.symbolic: scene graph, relations, towers, the fast symbolic effect model."""
