# only a comment: no mapping at all
