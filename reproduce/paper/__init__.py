"""The paper's artefacts from a results tree: Tables 3-4 (tables.py), Figures 4-8 (figures.py)
with the searches' figures (search_figures.py), and compare.md, the rerun checked against the
published numbers (compare.py)."""
