# Build the example loop and the replay check, with the flags rabc tests the
# export with.
CC ?= cc
CFLAGS ?= ${cflags}

all: example replay

example: main.c ${objs} ${P}.h ${core}.h
	$$(CC) $$(CFLAGS) -o $$@ main.c ${objs} -lm

replay: replay.c ${objs} ${P}.h ${core}.h
	$$(CC) $$(CFLAGS) -o $$@ replay.c ${objs} -lm

bench: bench.c ${objs} ${P}.h ${core}.h
	$$(CC) $$(CFLAGS) -o $$@ bench.c ${objs} -lm

clean:
	rm -f example replay bench

.PHONY: all clean
