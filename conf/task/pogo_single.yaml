# Paper B's single jump: the episode ends at the first landing (or after 500 steps). Its reward
# (the height reward; task.reward.kind=efficiency for height per power), the reward's
# normalization and the observation are the schema's defaults (hydraulic_hop/config/pogo.py,
# task.py); a jump is one landing (task.jumps=1).
name: pogo_single
system: pogo
