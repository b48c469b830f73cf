"""fixed"""
