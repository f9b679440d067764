"""`stsmc calibrate` (`run`): the search for the setup nearest the paper's tables;
`analysis`: best.yaml, the summary, the claims near the paper; `rerun`: best.yaml's check (the
inference's too); `markdown`: the report section."""
