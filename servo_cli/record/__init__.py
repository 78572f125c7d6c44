"""From trajectories to results on disk: metrics, analyses, the comparison with the paper, files and
manifests."""
