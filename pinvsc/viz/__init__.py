"""What a user looks at: matplotlib figures (:mod:`.plotting`) and the static Meshcat animation (:mod:`.animate`)."""
