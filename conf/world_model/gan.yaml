# SMBAE: a conditional GAN G(s, a, η) with a least-squares discriminator D(s, a, s') (docs/design.md, "Learning");
# the same as world_model.type=gan
type: gan
