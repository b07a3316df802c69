# No novelty scorer: the variance is the only uncertainty the records and predictions hold.
scores: []
