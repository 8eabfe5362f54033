"""The paper's three criteria of a dynamic walk, one module each.

Stability (sec. 4), maximum speed (sec. 5) and energy consumption (sec. 6).
"""
