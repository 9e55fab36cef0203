# Plain Gaussian exploration from the policy; no world model is trained. The same as
# mbae.enabled=false: the mbae keys stay, and are ignored.
enabled: false
