"""Curated frozen-state suites (JSONL, versioned ids)."""
