"""bow_cloth_perception: hand extraction from the head RGB-D camera and the human task frame (eq. 1).

Glove detection and 3-D centres (:mod:`~bow_cloth_perception.hands`), the per-hand filter
(:mod:`~bow_cloth_perception.tracking`) and the node (:mod:`~bow_cloth_perception.hand_extraction_node`).
"""
