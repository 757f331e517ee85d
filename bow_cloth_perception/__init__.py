"""bow_cloth_perception: hand extraction from the head RGB-D camera and the human task frame (eq. 1).

Registered as an ament package; its node arrives with the hand-extraction issue.
"""
