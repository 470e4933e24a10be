"""bedload.twophase"""
