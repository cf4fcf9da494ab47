"""The ground floor: domain types, the shape vocabulary, step records, stored texts.

Every room may import it; it imports nothing of the project (docs/architecture.md)."""
