"""bedload.laws"""
