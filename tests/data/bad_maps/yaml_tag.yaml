size: !!int 20
