"""Machinery shared by every layer: crash-safe files, directory locks, the machine's cores."""
