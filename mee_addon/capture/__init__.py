"""Readers for what a capture session records: watch CSVs and head-camera video."""
