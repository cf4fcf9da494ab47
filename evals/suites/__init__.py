"""Frozen-state suites: the item format, the catalog, curated and generated builders, exports.

The shipped suite files (JSONL, gzipped JSONL) live beside the modules."""
