"""Synthetic capture sessions: what a performer with two watches and a head camera would record."""
