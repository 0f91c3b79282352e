randomize: &r {x: *r}
