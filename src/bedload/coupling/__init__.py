"""bedload.coupling"""
