"""The shared text encoder (all-MiniLM-L6-v2), at the ground: it imports no project package."""
