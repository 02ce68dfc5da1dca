"""Rendering helpers shared by every generated table and figure: Markdown tables and numbers
(markdown.py), matplotlib set-up and saving (plotting.py), and the excerpts README and the docs
quote from generated tables (readme.py)."""
