"""Bundled YAML configs (data): vehicles/, scenarios/, models/, shields/, train/. Keys equal dataclass fields."""
