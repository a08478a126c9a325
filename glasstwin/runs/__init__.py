"""Running cells: the one rollout loop (:mod:`.rollout`), named policies and brains (:mod:`.simulate`),
N-cell evaluations of learned policies (:mod:`.evaluate`) and split tests (:mod:`.sweep`)."""
