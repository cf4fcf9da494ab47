"""The run report: its document, sections, figures, replays and scene snapshots."""
