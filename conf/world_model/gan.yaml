# SMBAE: a conditional GAN G(s, a, η) with a least-squares discriminator D(s, a, s') (DESIGN.md §5);
# the same as world_model.type=gan
type: gan
