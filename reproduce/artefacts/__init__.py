"""The paper's artefacts from a results tree: loading, Tables 3-4, Figures 4-8, the
comparison with the published numbers."""
