"""`stsmc tune` (`run`): equal-budget tuning; `fronts` (Pareto fronts), `decisions` (a tuned
claim in one setup), `analysis` (the tuned claims over the setups), `figures`, `markdown` (the
report section) and `install` (claims.json and figures/ written)."""
