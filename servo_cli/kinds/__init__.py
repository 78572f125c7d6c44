"""The contract between the core and the papers: the registry of papers, the kinds they offer, what
a kind is given."""
