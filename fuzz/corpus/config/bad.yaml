filters: [{median: {}}]
