"""`stsmc infer` (`run`): ABC-SMC with pyabc (`abc_smc`; its kernel, prior and ε: `kernel`; its
database's own tables: `history`); `analysis`: the posterior, identification, claims;
`weighted`: weighted statistics."""
