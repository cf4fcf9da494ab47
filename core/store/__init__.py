"""The run store: SQLite (WAL), named append-only migrations."""
