"""Characterization: the Allan family of deviations, their EDF and confidence intervals, and
noise identification (NIST SP1065; Greenhall & Riley 2003; Riley & Greenhall 2004).
"""
