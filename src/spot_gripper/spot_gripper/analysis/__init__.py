"""Analysis of runs and recorded bags: metrics (:mod:`.metrics`), figures, identification."""
