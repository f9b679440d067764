"""`stsmc infer` (`run`): ABC-SMC with pyabc (`abc_smc`; its kernel, prior and ε: `kernel`; its
database's own tables: `history`); `analysis`: what it says — the posterior and identification
(`posterior`), the claims (`claims`), the generations (`generations`), the calibration placed in
it (`calibration`), its `tables`, `figures` and report section (`markdown`); `weighted`:
weighted statistics."""
