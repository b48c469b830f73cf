# bad design: a flow list that never closes
name: [textbook_nrc, 2
