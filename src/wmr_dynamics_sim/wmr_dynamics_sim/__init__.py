"""Dynamic model of the differential-drive WMR (IMECE2003-43493, eqs. 1-5) and the plant simulator node."""
