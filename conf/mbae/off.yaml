# Plain Gaussian exploration from the policy; no world model is trained.
enabled: false
